"""Train (and test) Depth360 from a checkout: `python train.py [+experiment=<name>] [key=value ...]`.

The same as the installed console script ``depth360-train``; the configs are the package's
(``src/depth360/conf``, linked as ``conf/``).
"""

from depth360.train import main

if __name__ == "__main__":
    main()
