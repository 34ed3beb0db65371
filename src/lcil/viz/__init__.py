"""Pictures: one figure saver, the shared colours, and the map drawn with matplotlib.

Headless by design: importing it selects matplotlib's Agg backend.
"""
