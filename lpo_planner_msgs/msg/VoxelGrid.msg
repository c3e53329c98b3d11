# A dense 3-D occupancy grid of axis-aligned cubic cells: the planner's collision map.
#
# Cell (x, y, z), with 0 <= x < size_x, 0 <= y < size_y, 0 <= z < size_z, covers the box
#   [origin + (x, y, z) * resolution, origin + (x + 1, y + 1, z + 1) * resolution]
# in header.frame_id.
#
# Index order of data: x fastest, then y, then z:
#   data[x + size_x * (y + size_y * z)]
# (numpy: occupancy.reshape((size_x, size_y, size_z)) of data in Fortran order,
#  i.e. np.asarray(data).reshape((size_z, size_y, size_x)).transpose(2, 1, 0)).

# Frame of origin and of the cells (header.frame_id), and the time the map was taken.
std_msgs/Header header

# Minimum corner of cell (0, 0, 0), in meters, in header.frame_id.
geometry_msgs/Point origin

# Edge length of one cubic cell, in meters. Must be finite and > 0.
float64 resolution

# Number of cells along x, y and z (cells, each > 0).
uint32 size_x
uint32 size_y
uint32 size_z

# Occupancy of each cell, size_x * size_y * size_z entries in the index order above:
# 0 = free, > 0 = occupied (the value itself carries no further meaning).
uint8[] data
