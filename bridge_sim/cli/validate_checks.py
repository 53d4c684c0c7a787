"""validate --out DIR, checked before any work."""
from __future__ import annotations

import os
from pathlib import Path

from bridge_sim.analysis import validation as V

#: the files --out DIR receives (issue 12.9: never overwritten without --force)
OUTPUT_FILES = ('fd_vs_msm.csv', 'regimes.csv', 'regime_histories.csv', 'bifurcation.png',
                'regimes.png')


def check_out_dir(out, force: bool = False) -> Path | None:
    """--out DIR, checked before any work: a directory, or creatable as one, whose output
    files do not exist yet (unless ``force``) and are not symbolic links."""
    if not out:
        return None
    path = Path(out)
    links = [f for f in OUTPUT_FILES if (path / f).is_symlink()]
    if links:
        raise V.ValidationError(f'--out {out}: {links[0]} is a symbolic link: refusing to write '
                              'through it')
    present = [f for f in OUTPUT_FILES if (path / f).exists()]
    if present and not force:
        raise V.ValidationError(f'--out {out} already holds {", ".join(present)}: refusing to '
                              'overwrite; pass --force or choose another directory')
    if os.path.lexists(path) and not path.exists():
        raise V.ValidationError(f'--out {out}: a symbolic link that leads nowhere (dangling, or '
                              'a loop); give a real directory (created if needed)')
    if path.exists() and not path.is_dir():
        raise V.ValidationError(f'--out {out}: exists and is not a directory; give a directory '
                              '(created if needed)')
    if not path.exists():
        parent = next((p for p in path.parents if p.exists()), Path('.'))
        if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
            raise V.ValidationError(f'--out {out}: cannot create it ({parent} is not a writable '
                                  'directory)')
    elif not os.access(path, os.W_OK | os.X_OK):
        raise V.ValidationError(f'--out {out}: the directory is not writable')
    return path
