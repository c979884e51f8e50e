"""Analysis: run metrics and plots. May import every lower layer.

Layer: may import net, scenario, model, frames.
"""
