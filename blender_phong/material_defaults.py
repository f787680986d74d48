"""The study material's defaults, in one place: ``scene.Material``'s, and those of every
program that builds study materials (linear RGB coefficients, the exponent, the specular
model)."""

#: k_a: a dim grey so unlit sides are not pitch black.
AMBIENT = (0.05, 0.05, 0.05)
#: k_d, where the user's material has no colour to inherit.
DIFFUSE = (0.8, 0.8, 0.8)
#: k_s.
SPECULAR = (0.5, 0.5, 0.5)
#: p.
EXPONENT = 32.0
#: the specular model (a ``variants.SPECULAR_MODELS`` name).
SPECULAR_MODEL = "phong"
