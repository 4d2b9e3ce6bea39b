backend: {type: scripted}
parameters: {d_safety: 1.0}
