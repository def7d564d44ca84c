import sys

from antid_cli import main

sys.exit(main())
