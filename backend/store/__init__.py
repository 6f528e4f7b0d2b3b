"""backend.store"""
