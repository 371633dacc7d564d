"""Platform controllers: how the mobile base follows the hand."""
