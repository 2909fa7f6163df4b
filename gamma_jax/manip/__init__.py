"""Physics-guided adaptive manipulation: plan along the estimated joint, refit it to the actual motion, replan.

`types` (JointEstimate, Plan, RefitResult pytrees), `planner` (plans, receding-horizon heads, replanning),
`refit` (the Hungarian-matched refit of psi), `plot` (the refit figures).
"""
