"""Generic estimation: Kalman (linear, extended, unscented) and particle filters; the models
are arguments, so one algorithm serves every tracker."""
