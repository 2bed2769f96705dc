"""Analytic Euler-Bernoulli eigenvalues and finite-element convergence figures.

Source: the project's shared reference "beam_eigenvalues.md": roots computed to
30 digits with mpmath, agreeing with Thomson (Theory of Vibration with
Applications, App. D) and Blevins (Formulas for Natural Frequency and Mode
Shape, Table 8-1).  lambda_n = beta_n L and omega_n = (lambda_n / L)^2 sqrt(EI / rhoA).
"""

# First five elastic lambda_n per (left, right) end conditions.
LAMBDA = {
    ("clamped", "free"): [1.875104069, 4.694091133, 7.854757438, 10.99554073, 14.13716839],
    ("pinned", "pinned"): [3.141592654, 6.283185307, 9.424777961, 12.56637061, 15.70796327],
    ("clamped", "pinned"): [3.926602312, 7.068582746, 10.21017612, 13.35176878, 16.49336143],
    ("clamped", "clamped"): [4.730040745, 7.853204624, 10.99560784, 14.13716549, 17.27875966],
    ("free", "free"): [4.730040745, 7.853204624, 10.99560784, 14.13716549, 17.27875966],
    ("pinned", "free"): [3.926602312, 7.068582746, 10.21017612, 13.35176878, 16.49336143],
    ("clamped", "sliding"): [2.365020372, 5.497803919, 8.639379829, 11.78097245, 14.92256510],
    ("sliding", "pinned"): [1.570796327, 4.712388980, 7.853981634, 10.99557429, 14.13716694],
}

# Rigid-body modes at zero frequency, listed before the elastic ones.
RIGID_BODY_MODES = {("free", "free"): 2, ("pinned", "free"): 1}

# Cantilever mode shape phi(x) = cosh bx - cos bx - s_n (sinh bx - sin bx); with it the
# integral of phi^2 over x/L in [0, 1] is 1 and |phi(L)| = 2.
CANTILEVER_S = [0.7340955138, 1.018467319, 0.9992244965]

# Consistent-mass Hermite element, clamped-free, L = EI = rhoA = 1: lambda_1..3 by element count.
CONSISTENT_CLAMPED_FREE = {
    1: [1.87955621, 5.89973670],
    2: [1.87555726, 4.71396590, 8.66931849],
    4: [1.87513473, 4.69682513, 7.88510574],
    8: [1.87510602, 4.69427880, 7.85714587],
    16: [1.87510419, 4.69410312, 7.85491356],
    32: [1.87510408, 4.69409189, 7.85476730],
}
CONSISTENT_PINNED_PINNED = {
    2: [3.14778632, 6.61950184, 10.49474415],
    4: [3.14200050, 6.29557264, 9.51049541],
    8: [3.14161848, 6.28400101, 9.43083886],
    16: [3.14159427, 6.28323696, 9.42516807],
}
