# guised: see daemon/
