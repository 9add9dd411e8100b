import sys

from naf_bench.cli import main

sys.exit(main())
