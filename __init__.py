"""cornerlab: a Drake digital twin of an industrial robot's path accuracy at sharp corners.

The repository root is this package (see pyproject.toml), so each capability sits in a
top-level folder named for it: models/, kinematics/, systems/, diagrams/, planning/, runs/.
Nothing here imports pydrake, so ``cornerlab --help`` stays instant.
"""

__version__ = "0.1.0"
