"""Evaluate a trained run's last checkpoint, optionally recording a video.

    python examples/eval.py runs/<run>                       # 32 deterministic episodes
    python examples/eval.py runs/<run> --episodes 8 --video cheetah.mp4
    MUJOCO_GL=egl python examples/eval.py runs/<run> --video out.gif   # headless machines

The same command is installed as ``acppo-eval``. The run directory is not modified.
"""

from acppo.evaluation import main

if __name__ == "__main__":
    main()
