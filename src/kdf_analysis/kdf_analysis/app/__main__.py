"""``python -m kdf_analysis.app``: the ``kdf`` command."""
import sys

from kdf_analysis.app.main import main

sys.exit(main())
