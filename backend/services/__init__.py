"""backend.services"""
