import sys

from mhi_mujoco.cli import main

sys.exit(main())
