import sys

from gbnn_mission.cli import main

sys.exit(main())
