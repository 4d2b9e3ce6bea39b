"""The paper's view-planning equations: inspection view poses and exploration headings (pure)."""
