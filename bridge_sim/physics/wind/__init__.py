"""Wind input: mean-speed profiles U(t) and turbulence along the span.
"""
