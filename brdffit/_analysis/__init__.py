"""Analysis: comparing models, choosing the cheapest adequate one, albedo and colour."""
