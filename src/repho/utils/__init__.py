"""Small utilities every stage may import (file writing, logging helpers)."""
