"""validate --out DIR, checked before any work."""
from __future__ import annotations

from pathlib import Path

#: the files --out DIR receives (issue 12.9: never overwritten without --force)
OUTPUT_FILES = ('fd_vs_msm.csv', 'regimes.csv', 'regime_histories.csv', 'bifurcation.png',
                'regimes.png')


def check_out_dir(out, force: bool = False) -> Path | None:
    """--out DIR, checked before any work by the one output path (bridge_sim.io): a
    directory, or creatable as one, reached through no symbolic link, whose output files
    do not exist yet (unless ``force``) and are regular files if they do."""
    from bridge_sim.io import check_output_dir, check_output_file

    if out is None:
        return None
    path = check_output_dir(out, '--out', create=False)
    if path.is_dir():
        for f in OUTPUT_FILES:
            check_output_file(path / f, f'--out {f}:', force=force)
    return path
