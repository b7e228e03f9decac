"""The model: the inputs (`params`), the single-trial API and the tick-by-tick engine
(`engine`) over the compiled core, and a trial's time series as CSV (`timeseries`).
No rclpy."""
