"""backend.executor"""
