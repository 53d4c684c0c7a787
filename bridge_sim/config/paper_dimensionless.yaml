# The case study of Di Nino & Luongo, Appl. Sci. 2020, 10, 1689, as the paper prints its
# dimensionless groups (Sec. 6): they reproduce Table 1 without the rounding of the
# dimensional inputs (case_study.yaml gives rho2 = 0.024095, Lambda2 = 1160.55).
# ce = 0.223 is the paper's printed value (the sum of its rounded Appendix A values
# 0.20 + 0.023); its own dimensional inputs give ce = 0.2263, which is what its Table 1
# uc = 0.70 and Uc = 34.13 m/s correspond to. `bridge-sim analyze --config` on this file
# shows both.
dimensionless:
  rho2: 0.023997       # beam-to-cable stiffness ratio EbIb / (T0 l^2)
  Lambda2: 1161.79     # Irvine-Caughey parameter (k l)^2 EcAc / T0
  eta_b: 0.0011        # deck Kelvin-Voigt damping, eta_b Omega
  eta_c: 0.000056      # cable Kelvin-Voigt damping, eta_c Omega
  ce: 0.223            # external damping (ce_b + ce_c) Omega l^2 / T0
  b1: -0.386264        # aerodynamic b_i Omega^2 l^3 / T0, linear
  b3: -54.5443         # cubic
  b5: 4978.17          # quintic
scale:
  span: 195.0          # l [m]
  Omega: 0.250768      # sqrt(T0/m)/l = sqrt(g / (8 d)) of the paper's inputs [rad/s]
  strouhal: 0.06       # Strouhal number [1]
  width: 2.0           # deck width b along the wind [m]
  sag: 19.5            # cable sag [m] (only to draw the cable)
