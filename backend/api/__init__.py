"""backend.api"""
