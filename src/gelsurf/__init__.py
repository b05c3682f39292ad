"""gelsurf: polymer gels with swelling material surfaces (coupled large-deformation
elasticity and solvent transport in a body and in a membrane on its boundary)."""

__version__ = "0.1.0"

