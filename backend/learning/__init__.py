"""backend.learning"""
