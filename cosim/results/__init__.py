"""cosim/results"""
