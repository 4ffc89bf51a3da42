"""The batched episode machine behind the envs: episode parameters, the compiled step kernel,
the batch and its recordings, the reward, the rate shield, and the nominal twins that
planners score commands on. Imports every other room.
"""
