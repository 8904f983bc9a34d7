"""Fleet server: receives truck uploads, stores them in PostGIS, serves friction maps."""
