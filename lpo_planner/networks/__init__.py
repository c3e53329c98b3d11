"""The five networks of the paper: CVAE encoder/decoder, voxel encoder + validity network,
SDF encoder + minimum-distance network (REFERENCE section 4), and their loading."""
