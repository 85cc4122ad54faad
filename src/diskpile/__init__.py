"""diskpile: Distinct Element Method experiments on 2D piles of frictional disks.

The data flow is config -> build/deposit -> integrate -> relax -> perturb ->
Frame pair -> measure -> theory -> report. See ARCHITECTURE.md.

Room: the package's version and nothing else. Imports nothing of diskpile.
"""

__version__ = "0.8.0"
