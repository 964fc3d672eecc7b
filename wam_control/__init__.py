"""Chapter 2 and chapter 4 controllers for the Barrett WAM (Braganza 2007)."""
