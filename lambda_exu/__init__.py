"""lambda_exu: the flexible λ-robot as an Exudyn FFRF plant.

The plant is built from the reduced links of :mod:`reduction` (which are built
from the beam FE of :mod:`fem_data`); controllers from :mod:`control` are called
from its pre-step hook; :mod:`studies` runs scenarios and parameter studies.
"""

__version__ = "0.1.0"
