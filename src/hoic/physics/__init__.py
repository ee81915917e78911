"""Physics of the hand–object interaction: contacts, the surface-contact model and its QP, and
the physics audit of sequences.

Import the modules directly (`hoic.physics.contacts`, `hoic.physics.surface_contact`,
`hoic.physics.qp`, `hoic.physics.penetration`, `hoic.physics.audit`); this package imports none
of them, so that reading contacts never pays for loading the numba kernels.
"""
