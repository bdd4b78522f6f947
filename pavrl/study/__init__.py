"""Studies: grids of conditions x seeds, their aggregation and statistics."""
