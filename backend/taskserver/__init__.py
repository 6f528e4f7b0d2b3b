"""backend.taskserver"""
