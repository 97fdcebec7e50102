"""The concrete pump (paper section IV): oil side, pistons, S-valve changeover, concrete side and pipeline forces."""
