"""``python -m turni_lab.experiments.chapter6 [OUT] [--quick]``: the chapter-6 figures and report."""

import sys
from pathlib import Path

from turni_lab.experiments.chapter6.report import main

print(main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/chapter6"), quick="--quick" in sys.argv))
