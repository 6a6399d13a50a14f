"""The package version, in a module of its own so that ``api`` and ``cli`` need not import the
package (whose ``__init__`` imports ``api`` lazily: a cycle otherwise)."""

__version__ = "0.1.0"
