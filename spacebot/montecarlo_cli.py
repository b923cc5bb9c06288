def AddMonteCarloParser(sub, add_margin):
    pass
