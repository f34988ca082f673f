"""`python tools/bench [PART] [args]` (what `./kajiya bench` runs): the benchmark package's command line."""
import pathlib
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))     # tools/: this package, addon_loader
from bench import main  # noqa: E402

sys.exit(main())
