"""musician plugin ``xylophone_psyonic``: a Psyonic-like hand learns to strike a xylophone by ear
(seed 002, "Learning Tone"). Heavy libraries load lazily; importing the package is cheap."""
