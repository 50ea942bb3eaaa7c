"""Numerical simulation of the closed loop (casadi) and the starts it runs from."""
