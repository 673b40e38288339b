import sys

from uav_jsbsim.cli import main

sys.exit(main())
