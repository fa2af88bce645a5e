"""What is ridden: ramps (cross-sections: quarter pipe, superpipe, curvature ramps,
surveyed splines) and pumping laws (how the rider raises the centre of mass)."""
