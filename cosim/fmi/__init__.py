"""cosim/fmi"""
