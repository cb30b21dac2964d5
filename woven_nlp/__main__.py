import sys

from woven_nlp.cli.main import main

sys.exit(main())
