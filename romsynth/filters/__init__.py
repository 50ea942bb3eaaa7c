"""The ROM safety filter kappa (Definition 1) and its construction from a problem."""
