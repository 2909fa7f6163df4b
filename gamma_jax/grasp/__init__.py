"""GAMMA's second stage: grasp and push proposals on a partial cloud (`proposals`, typed as `types.Proposals`, the
hand's box model in `hand`, normals in `normals`, figures in `plot`) and the part-aware affordance scorer."""
