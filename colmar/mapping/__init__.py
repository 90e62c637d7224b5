"""The team's shared maps: TSDF surface, occupancy/frontier grid, visit cells."""
