"""A balance controller for the kick: capture-point feedback on the support ankle, hip and arms."""
