#!/usr/bin/env python3
"""Command line of the S(wi)SS EXR regrade tool (no Blender needed): see core/regrade.py.

    python tools/swiss_regrade.py render_0001.exr -o graded.exr --weight sss1_back=2
"""
import os
import sys

if __name__ == "__main__":  # started as written (tools/swiss_regrade.py): the project's Python, tools/_env.py
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _env
    _env.ensure("numpy", "OpenEXR")

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from core import regrade  # noqa: E402

if __name__ == "__main__":
    sys.exit(regrade.main())
