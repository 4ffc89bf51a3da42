"""The plants the body can be and the errors it flies with: plant distributions, the crew
population and its interval bounds, the error sources (jets, gyro, torques) and their
calibration priors. Imports physics only.
"""
