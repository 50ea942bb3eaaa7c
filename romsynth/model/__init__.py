"""The symbolic model: the discrepancy d, Lie derivatives, the error coordinates and
their exact dynamics, and the charts that invert them."""
