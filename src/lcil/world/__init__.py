"""The world the car learns in: the nine behaviours (routes on the map, as data) and the
expert that demonstrates them. Built on `lcil.sim`; read by the environment and the data.
"""
