"""pavrl's version (its own module, so that checkpoints can record it without importing the
package's lazy front door)."""

__version__ = "0.1.0"
