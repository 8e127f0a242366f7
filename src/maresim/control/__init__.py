"""Controllers of section III: velocity controllers, vertical modes, allocation, and their gains."""
